"""Run metrics: tracking, spectra, chattering, statistics, the lab's band, consistency."""

# Table 6's window of run time (the paper's): the chattering metrics' window unless a scenario
# names another
TABLE6_WINDOW_S = (10.0, 15.0)
