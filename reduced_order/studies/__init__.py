"""Studies over many designs or devices: calibration to measured frequencies, Monte Carlo."""
