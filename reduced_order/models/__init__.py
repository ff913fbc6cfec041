"""Reduced-order models and their reductors.

* :mod:`.modal_model` — :class:`ModalModel` (M, C, K, gyroscopic and input matrices);
* :mod:`.reductors` — symmetric and imperfect device to a :class:`ModalModel`;
* :mod:`.stepper` — exact zero-order-hold stepping (the MemsGyro FMU's integrator);
* :mod:`.drive_curve`, :mod:`.geometric_nonlinearity` — the rod's static drive curve and the
  tethers' geometric nonlinearity as terms of the modal equations;
* :mod:`.nonlinear_stepper` — stepping with those terms (MemsGyro's ``geometric_nonlinearity``);
* :mod:`.electronics` — the discrete-time drive and sense electronics (PLL, AGC, demodulators);
* :mod:`.statespace`, :mod:`.baseband` — python-control systems with named signals.

All but the last two need only numpy and scipy and are vendored into the FMUs.
"""
