"""The lab's workflow on the twin: identify the table, iterate the drive, play it back.

One concept per module (docs/workflow.md walks a test day):

* ``twin``         runs the closed loop, passing any extra ``simulate()`` keyword through;
* ``spectral``     frequency-domain integration: consistent x, v, a from an acceleration;
* ``excitation``   band-limited white / pink noise and chirps as reference triples;
* ``frf``          the H1 estimate, coherence, resonances and the usable band;
* ``linear_model`` the linearised twin's analytic closed-loop response (PID, TVC);
* ``identify``     an identification run end to end, saved as HDF5 + CSV;
* ``drive_file``   the drive file ``shaketable run --drive`` plays back;
* ``iterate``      offline transfer-function iteration with a level schedule;
* ``drives``       ``iterated_drive(record, ...)``: the entry point ``compare`` calls;
* ``plots``        FRF and convergence figures.
"""
