"""Classical trackers under the common ``Tracker`` interface, for the benchmark.

``ncc`` is template matching alone; ``filtered`` fuses it with a Kalman, extended
Kalman, unscented Kalman or particle filter; ``opencv`` wraps CSRT, KCF and MIL.
"""
