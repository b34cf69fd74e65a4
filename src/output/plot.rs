//! Plots (issue 4): placeholder, filled in by the plotting work.
