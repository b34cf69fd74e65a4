//! Fits for the studies (issue 4): placeholder, filled in by the fits work.
