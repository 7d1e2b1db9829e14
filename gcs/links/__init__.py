"""The emulated MAVLink links of `gcs up` (`relay`): the impairment model of `gcs.bus.link_channel` applied for
real between each vehicle and its agent."""
