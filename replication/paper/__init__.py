"""The paper layer, built on :mod:`replication.engine`: the paper's theorems
(``theory``) and the cluster bounds (``clusters``), one seeded module per
experiment (``experiments/``), the claims registry with each figure's checks
(``claims/``), one script per figure (``figures/``), the report (``report``),
the command line (``cli``) and the one place for paths (``paths``)."""
