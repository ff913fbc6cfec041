"""python-control analysis of the reduced-order models and the loop designs.

* :mod:`.responses` — frequency responses, scale factor, mode split, bandwidth;
* :mod:`.sense_chain` — what the electronics will read: lock frequency, sense outputs of an
  imperfect device;
* :mod:`.summary` — the typed summary of a reduced-order model (``gyro-fmu rom``);
* :mod:`.coupled` — imperfection figures (quadrature, cross-axis) of an imperfect device;
* :mod:`.loops` — PLL, AGC, sense filter, force-rebalance and quadrature-control designs with
  margins;
* :mod:`.noise_budget`, :mod:`.sensor` — noise PSDs, Allan deviation, the error budget and the
  baseband sensor (GyroSensor.fmu's model);
* :mod:`.backbone` (:mod:`.backbone_plot`) — the drive backbone f_D(a) and a_1%;
* :mod:`.mode_matching` — electrostatic tuning of the tilt towards the drive and its bias loop;
* :mod:`.plots` — figures (matplotlib's object API, no global backend).
"""
