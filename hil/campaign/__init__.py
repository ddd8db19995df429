"""The fault campaign (issue 15): every fault kind on each scenario and seed, each run judged against the
safe reactions of docs/safety.md. `matrix` says what runs, `task` runs one (a scenario with its fault,
on a rig of its own), `safety` judges it, `table` prints the rows; pytest-xdist spreads the matrix over
one machine's cores (tests/test_campaign.py), Dask's distributed scheduler over several (`cluster`)."""
