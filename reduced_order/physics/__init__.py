"""The full-order device physics (numpy and scipy only; vendored into MemsGyro.fmu).

* :mod:`.design` — the validated design, its fields with units, descriptions and bounds;
* :mod:`.presets` — the named designs with fitted rotors;
* :mod:`.tether` — exact Timoshenko and torsion tip dynamic stiffness of one tether;
* :mod:`.modes` — the exact modes of the symmetric device (drive, tilt, bounce);
* :mod:`.coupling` — gyroscopic coupling g from the modal fields;
* :mod:`.imperfect_tethers`, :mod:`.imperfect_device` — a six-dof rotor on four differing tethers;
* :mod:`.electrostatics` — electrostatic stiffness of the sense electrodes;
* :mod:`.fem` — an independent Timoshenko finite-element model (verification);
* :mod:`.annular_plate` — the rotor as a free Kirchhoff annular plate: Ritz matrices per
  circumferential harmonic; :mod:`.annular_plate_exact` — its exact (Bessel) frequencies.
"""
