# A GitHub Actions workflow for your own repository: fly your simulator tests on every push and
# show the verdicts in the CI. Copy it to .github/workflows/sitl.yml and adjust the three marked
# lines (how to install quadsitl, where your tests are, the pytest options).
#
# Your tests use the `sitl` pytest fixture (installed with quadsitl; see sitl/pytest_plugin.py and
# examples/ci/test_hover_payload.py). The JUnit XML (pytest's --junitxml) and each test's simulator
# files (--sitl-log-dir: stdout, stderr, scenario, CSV log, summary.json and report.html, the HTML
# flight report: verdicts, plots, events; it opens offline) are uploaded as artifacts, also when the
# tests fail.
name: sitl

on:
  push:
  pull_request:
  workflow_dispatch:

permissions:
  contents: read

jobs:
  flight-tests:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    env:
      # (1) how to install the simulator: a release, or the repository at a tag/commit, e.g.
      #     "quadsitl @ git+https://github.com/<owner>/quadsitl@v0.1.0"
      QUADSITL: "quadsitl"
      # numba keeps its compiled kernels here (restored by the cache step: faster start-ups)
      NUMBA_CACHE_DIR: ${{ github.workspace }}/.numba-cache
    steps:
      - uses: actions/checkout@v4

      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip

      - name: Cache numba's compiled kernels
        uses: actions/cache@v4
        with:
          path: .numba-cache
          key: numba-${{ runner.os }}-py311-${{ hashFiles('**/requirements*.txt', '**/pyproject.toml') }}

      - name: Install the simulator and the test tools
        run: |
          python -m pip install --upgrade pip
          python -m pip install "$QUADSITL" pytest mavsdk

      - name: Flight tests
        # (2) your tests, (3) the options: --sitl-speedup, --sitl-seed, --sitl-payload-kg, ...
        run: >-
          python -m pytest tests
          --junitxml=reports/junit.xml
          --sitl-log-dir=reports/sitl

      # An endurance gate with its own JUnit report, once your quadsitl has `sitl endurance`:
      # - name: Endurance gate
      #   if: ${{ !cancelled() }}
      #   run: >-
      #     sitl endurance --junit reports/endurance.xml --report reports/endurance.html
      #     --require-flight-time 12 --require-landing-soc 15

      - name: Upload the JUnit report and the simulator logs
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: sitl-reports
          path: |
            reports/*.xml
            reports/*.html
            reports/sitl/
          if-no-files-found: warn
          retention-days: 14
