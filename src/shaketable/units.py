"""Unit constants. SI inside; multiply to convert *to* SI, divide to convert *from* SI."""

G = 9.80665  # standard gravity, m/s^2
MM = 1e-3  # m
UM = 1e-6  # m
