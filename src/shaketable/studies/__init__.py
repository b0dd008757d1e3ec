"""Studies made of many runs: scenarios, the fault study, Q tuning, gain tuning, the records."""
