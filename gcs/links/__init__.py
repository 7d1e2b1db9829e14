"""Link emulation: one impairment model (`channel`) applied by the UDP relay of `gcs up` (`relay`), by the
receiving agent's bus (`delayline`), and by `gcs sim`."""
