"""The --estimator help text shared by the commands (no heavy imports: --help answers at once)."""

ESTIMATOR_HELP = ("none, ekf, ukf, aekf, aukf; anchors: aekf-paper, aukf-paper (the paper's "
                  "adaptive law as written), sage-husa, vb-akf (docs/estimation.md).")
