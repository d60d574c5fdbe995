# A CI matrix running the workspace sweep as 4 shards in parallel jobs, then merging them
# (GitHub Actions syntax; any CI with a matrix and artifacts does the same). The merge fails the
# pipeline with exit status 3 when a run breaks one of the sweep's or scene's expectations.
name: sweep
on: [push]
jobs:
  shard:
    runs-on: ubuntu-latest
    strategy:
      matrix:
        shard: [0, 1, 2, 3]
    steps:
      - uses: actions/checkout@v4
      - run: cargo build --release
      - run: target/release/koparka sweep sweeps/case_a_workspace.toml --shard ${{ matrix.shard }}/4 --out results
      - uses: actions/upload-artifact@v4
        with:
          name: shard-${{ matrix.shard }}
          path: results/results-*
  merge:
    needs: shard
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - run: cargo build --release
      - uses: actions/download-artifact@v4
        with:
          path: results
          merge-multiple: true
      - run: target/release/koparka sweep merge results
      - uses: actions/upload-artifact@v4
        with:
          name: sweep-results
          path: results
