"""The flexible four-bar crank-rocker (thesis Ch. 3-4, Sec. 7.5.1)."""
