"""Closed-loop system examples: an fmpy co-simulation master over MemsGyro.fmu,
DriveElectronics.fmu and SenseElectronics.fmu, rate-table profiles, and the ``gyro-fmu demo``
experiment (:mod:`~system_examples.closed_loop`, :mod:`~system_examples.profiles`,
:mod:`~system_examples.experiment`, :mod:`~system_examples.demo`)."""
