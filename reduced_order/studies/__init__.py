"""Studies over many designs or devices: calibration to measured frequencies, Monte Carlo
(vectorised, :mod:`.montecarlo`), and the modal and sensor-level Monte Carlo with yield at
scale on dask.distributed (:mod:`.distributed`)."""
