# eval: BOP dataset I/O, pose-error metrics, PR curves, the baseline methods.
