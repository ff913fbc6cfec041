"""python-control analysis of the reduced-order models and the loop designs.

* :mod:`.responses` — frequency responses, scale factor, mode split, bandwidth;
* :mod:`.sense_chain` — what the electronics will read: lock frequency, sense outputs of an
  imperfect device;
* :mod:`.summary` — the typed summary of a reduced-order model (``gyro-fmu rom``);
* :mod:`.coupled` — imperfection figures (quadrature, cross-axis) of an imperfect device;
* :mod:`.loops` — PLL, AGC, sense filter and force-rebalance designs with margins;
* :mod:`.plots` — figures (matplotlib's object API, no global backend).
"""
