"""Dispersion campaigns: sampled runs, avionics in the loop, statistics, KML and plots."""
