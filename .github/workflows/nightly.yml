name: nightly datasets

on:
  schedule:
    - cron: "0 2 * * *"
  workflow_dispatch: {}

jobs:
  nightly:
    runs-on: ubuntu-latest
    timeout-minutes: 360
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
      - name: Set up the environment
        run: make setup
      - name: Regenerate small datasets for all ten domains
        # Online: the paper's YCB meshes are downloaded (checksum-pinned) into the cache.
        run: make nightly WORKERS=$(nproc)
      - name: Upload datasets
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: nightly-datasets
          path: |
            datasets/nightly
            runs/nightly/nightly_report.json
