"""The rig boundary: datagrams, the twin as a rig, the protocol, the real-time loop."""
