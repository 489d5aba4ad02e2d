# .github/workflows/tandem.yml in the repository that holds your cell: my-cell.toml, its
# robot files, and scripts/tandem-ci.sh copied from tandem. The job installs tandem,
# runs the pipeline with its FPR/TPR gates and puts the markdown report into the job
# summary; it fails when a gate fails. TANDEM_GIT: the URL of tandem's repository.
# The run's flags are the ones docs/TUTORIAL.md found for my-cell.toml: use your cell's.
name: tandem
on: [push, pull_request]
jobs:
  gates:
    runs-on: ubuntu-latest
    env:
      TANDEM_GIT: https://example.org/tandem.git
    steps:
      - uses: actions/checkout@v4
      - run: sudo apt-get update && sudo apt-get install -y libopenblas-dev libssl-dev pkg-config
      - run: cargo install --locked --git "$TANDEM_GIT" tandem
      - run: bash scripts/tandem-ci.sh my-cell.toml --quick --no-fig14 --no-ds --gamma-offset 0.5 --random-train-points 24000
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: tandem-run
          path: tandem-run/
