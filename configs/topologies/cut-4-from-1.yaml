# Agent 4 stops hearing agent 1, which cuts 4, 3 and 2 off the leader: refused unless --force
scenario: ../square4.yaml
W: [[0, 1, 0, 0],
    [0, 0, 1, 0],
    [0, 0, 0, 1],
    [0, 0, 0, 0]]
B: [1, 0, 0, 0]
