"""Monte-Carlo robustness campaigns, above the core: the file, its samples, the runs, the store.

A campaign file (``config/campaigns/NAME.yaml``) names a base scenario, the controllers,
the number of samples, a seed and a distribution for each varied quantity::

    name: parameter_mismatch
    description: ...
    scenario: normal              # a shipped scenario's name, or a file (relative to here)
    overrides: []                 # -p overrides of the base, 'node:name:=value'
    controllers: [afsmc, lqr]     # every sample runs with each of them
    samples: 200                  # per cell of the grid (one cell without a grid)
    seed: 20                      # with the index, decides every sample
    duration: 30.0                # s, optional: the scenario's by default
    traces: 200                   # samples whose decimated trajectory is kept
    trace_dt: 0.01                # s between the points of a trace
    fault: {actuator: 2, mode: loe, effectiveness: 0.5, at: 10.0}   # optional base fault
    vary:
      mismatch.level: {dist: grid, values: [0.1, 0.2, 0.3]}
      mismatch.J_phi: {dist: uniform, low: -1.0, high: 1.0}
      fault.at: {dist: uniform, low: 2.0, high: 28.0}

The varied quantities, by namespace:

- ``plant.X`` (a numeric field of :class:`~hover_afsmc.core.params.PlantParams`): the
  value of X in the plant **and** in every controller's model (a different plant that
  the controllers know exactly);
- ``mismatch.X`` (a numeric field of PlantParams, or ``thrust_per_volt``, ``dac_limit``,
  ``amp_gain``, ``amp_limit`` of the rig's controller side): the relative error of the
  plant against the controllers' model.  The plant's X becomes ``X (1 + level d)``, with d
  drawn from the distribution and ``level`` the optional ``mismatch.level`` (1 without
  it); every controller's model keeps the value it had.  "J_phi 20 % off" is
  ``mismatch.J_phi`` on [-0.2, 0.2], or ``mismatch.level: 0.2`` with d on [-1, 1];
- ``rig.X`` (a numeric field of :class:`~hover_afsmc.core.rig.RigParams`): the rig of the
  plant, and the controllers' model of its output stage; ``rig.noise_seed`` with
  ``dist: seed`` gives each sample its own sensor noise (a hardware rig with noise);
- ``fault.X`` (``actuator``, ``mode``, ``effectiveness``, ``stuck_at``, ``at``): the one
  fault of the sample, over the campaign's ``fault`` (or the scenario's first fault);
  ``mode`` takes ``none``, ``loe``, ``lip`` (and the long names).  The sample's fault
  replaces the scenario's faults.

Distributions (``dist``):

- ``uniform``: ``low``, ``high``;
- ``normal``: ``mean``, ``std``, ``low``, ``high``: truncated to [low, high] (drawn by the
  inverse CDF of the truncated normal, never clipped: the bounds are never hit more often
  than the density says);
- ``grid``: ``values`` (a list), or ``low``, ``high``, ``n`` (n evenly spaced levels): the
  grids of a campaign form cells (their Cartesian product, first quantity slowest), and
  ``samples`` is per cell;
- ``choice``: ``values``: one drawn per sample with equal probability (names, integers);
- ``seed``: an integer in [0, 2^31 - 1] (``rig.noise_seed``).

Every sample is rebuilt from (campaign, index): sample i lies in cell ``i % cells``, and
each random quantity is drawn from its own PCG64 stream seeded by
``SeedSequence([seed, i, crc32(name)])``, so that adding or removing a quantity leaves the
draws of the others unchanged, and any engine on any machine builds the same sample.

The package, one module a part:

- ``spec``: the campaign, its quantities and distributions, a sample (plain data);
- ``reader``: :func:`read_campaign`, every key checked, the extremes built;
- ``sampling``: :func:`sample` rebuilds sample i from (seed, i); :func:`batches`;
- ``runner``: :func:`run_batch` runs samples on the engine
  (:func:`hover_afsmc.core.engine.run_batch`) and returns one row of metrics per sample
  and controller, streamed while the batch runs (no trajectory is kept but the decimated
  traces of the first ``traces`` samples).  It is a plain function of
  (campaign, indices): any engine can run it;
- ``cluster``: the runner on Dask (an embedded LocalCluster or a scheduler);
- ``store``: the Parquet results, resumable; ``report``: the report of a store.
"""
