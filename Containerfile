# The koparka image for the cluster files in deploy/ (Kubernetes, or any container runtime):
# koparka built from this repository, with the bundled scenes, sweeps and deploy files beside it.
#
#   podman build -f Containerfile -t koparka:0.1.0 .      # or: docker build -f Containerfile -t koparka:0.1.0 .
#   podman run --rm -v "$PWD/results:/results:Z" koparka:0.1.0 \
#       koparka sweep sweeps/restitution.toml --out /results/restitution
#
# deploy/README.md says how to get it onto a cluster. Only the paths the build needs are copied
# (not target/, recordings/ or .git), so the context can be the checkout as it is.

# The build: a release koparka, exactly the locked dependencies (Cargo.lock). benches/ is there
# because Cargo.toml names its files; shaders/ and scenes/ because the code includes some of them.
FROM docker.io/library/rust:1-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock README.md ./
COPY src src
COPY crates crates
COPY benches benches
COPY shaders shaders
COPY scenes scenes
RUN cargo build --release --locked --bin koparka \
    && install -D -m 0755 target/release/koparka /out/koparka

# The run: Debian slim with the binary on PATH and the repository's inputs in the working folder
# (a sweep names its scenes by paths from the sweep file, `../scenes/...`). The sweep commands need
# nothing beyond libc: the renderer's and the viewer's libraries are loaded only by `render`/`view`.
FROM docker.io/library/debian:bookworm-slim
COPY --from=build /out/koparka /usr/local/bin/koparka
WORKDIR /koparka
COPY scenes scenes
COPY sweeps sweeps
COPY deploy deploy
# Not root: the Kubernetes manifests run as this user (10001), with the results' volume made
# writable for it by fsGroup; /results is where they mount it.
RUN groupadd --gid 10001 koparka \
    && useradd --uid 10001 --gid 10001 --no-create-home --home-dir /nonexistent --shell /usr/sbin/nologin koparka \
    && install -d -o 10001 -g 10001 /results
USER 10001:10001
CMD ["koparka", "--help"]
