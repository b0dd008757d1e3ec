"""The run service: one run into its results folder, whoever asks for it.

``shaketable run`` (:mod:`~shaketable.service.simulated`), ``shaketable rig run``
(:mod:`~shaketable.service.on_rig`) and, through them, the dashboard's live run use it: it
checks the results folder and locks it before the work, streams the signals into its temporary
sibling (a simulated run) or writes them after the run (a rig run), writes the summary and the
other files and moves the folder into place whole, and returns the summary. The commands parse
their options before and print the summary after.
"""
