# Move the leader link from agent 1 to agent 3 (the ring stays): gcs topology apply configs/topologies/leader-at-3.yaml
scenario: ../square4.yaml
W: [[0, 1, 0, 0],
    [0, 0, 1, 0],
    [0, 0, 0, 1],
    [1, 0, 0, 0]]
B: [0, 0, 1, 0]
