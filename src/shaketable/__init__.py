"""shaketable: digital twin, sensor fusion and fuzzy sliding-mode control of shaking tables.

Implements and extends Rajabi Namini, Havangi and Abolmasoumi, "Controlling and Estimating the
Speed of Shaking Table by Fusing Camera, Encoder and Accelerometer using AUKF and Fuzzy Sliding
Mode Controller". SI units inside; conversions only at the edges (records in g, plots in mm).
"""

__version__ = "0.1.0"
