# .gitlab-ci.yml in the repository that holds your cell: my-cell.toml, its robot files,
# and scripts/tandem-ci.sh copied from tandem. The job installs tandem, runs the
# pipeline with its FPR/TPR gates, prints the markdown report into the job log and keeps
# it as an artifact shown on merge requests; it fails when a gate fails. TANDEM_GIT: the
# URL of tandem's repository. The run's flags are the ones docs/TUTORIAL.md found for
# my-cell.toml: use your cell's.
tandem-gates:
  image: rust:1.85
  variables:
    TANDEM_GIT: https://example.org/tandem.git
  before_script:
    - apt-get update && apt-get install -y libopenblas-dev libssl-dev pkg-config
    - cargo install --locked --git "$TANDEM_GIT" tandem
  script:
    - bash scripts/tandem-ci.sh my-cell.toml --quick --no-fig14 --no-ds --gamma-offset 0.5 --random-train-points 24000
  after_script:
    - cat tandem-run/report.md
  artifacts:
    when: always
    expose_as: tandem report
    paths:
      - tandem-run/report.md
      - tandem-run/report/
