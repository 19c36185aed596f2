# GitHub Actions workflow for a team's own repository: rehearse your controller in the twin on
# every push and pull request, and fail when it regresses against a committed baseline.
# Copy to .github/workflows/regress.yml in your repository, next to:
#   controller/pick_n_stack.py         your controller, control(arm, camera, task)
#   ci/suite.toml                      which tasks and seeds (examples/ci/suite.toml)
#   ci/baseline.json                   optional: an earlier `rexarm regress --json` (see below)
name: regress

on:
  push:
  pull_request:

env:
  REXARM_SIM_REPO: your-course/rexarm_sim   # where the twin is published (owner/name on GitHub)
  REXARM_SIM_REF: main                      # pin a tag or commit for reproducible baselines
  MUJOCO_GL: egl                            # headless rendering through Mesa's EGL

jobs:
  regress:
    runs-on: ubuntu-24.04
    timeout-minutes: 60
    permissions:
      contents: read
      checks: write          # the JUnit test report
      pull-requests: write   # the summary comment
    steps:
      - uses: actions/checkout@v4
      - name: Check out the twin
        uses: actions/checkout@v4
        with:
          repository: ${{ env.REXARM_SIM_REPO }}
          ref: ${{ env.REXARM_SIM_REF }}
          path: .rexarm_sim   # the suite's task paths point here: ../.rexarm_sim/tasks/...
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
          cache-dependency-path: .rexarm_sim/pyproject.toml
      - name: Install the twin
        run: |
          sudo apt-get update -qq
          sudo apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri
          # editable: the twin reads its models/ and tasks/ from the checkout
          python -m pip install -e ./.rexarm_sim
          # your controller's own dependencies, if any:
          if [ -f requirements.txt ]; then python -m pip install -r requirements.txt; fi
      - name: Regress
        run: |
          baseline=""
          if [ -f ci/baseline.json ]; then baseline="--baseline ci/baseline.json"; fi
          rexarm regress ci/suite.toml --no-progress $baseline \
            --json regress.json --junit regress.xml --markdown regress.md
      - name: Summary
        if: always()
        run: if [ -f regress.md ]; then cat regress.md >> "$GITHUB_STEP_SUMMARY"; fi
      - name: Test report
        if: always()
        uses: mikepenz/action-junit-report@v5
        with:
          report_paths: regress.xml
          check_name: rexarm regress
      - name: Comment on the pull request
        if: always() && github.event_name == 'pull_request' && hashFiles('regress.md') != ''
        uses: marocchino/sticky-pull-request-comment@v2
        with:
          header: rexarm-regress
          path: regress.md
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: regress
          path: regress.*
# To make a baseline: run the workflow (or `rexarm regress ci/suite.toml --json ci/baseline.json`
# locally on the same twin ref), commit regress.json as ci/baseline.json. From then on the job
# exits 1 when a task's success rate drops by more than 5 points or its mean score by more than
# 2 (--success-tolerance, --score-tolerance).
