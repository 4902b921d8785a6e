# The headless ATRS Dock image for campaign shards: the release binary built without the `gui`
# feature (no eframe, no windowing or GL libraries), the calibration, nothing else.
#   docker build -f deploy/k8s/Dockerfile -t atrs-dock:headless .
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --no-default-features --bin atrs

FROM debian:bookworm-slim
COPY --from=build /src/target/release/atrs /usr/local/bin/atrs
COPY --from=build /src/calib /calib
WORKDIR /work
ENTRYPOINT ["/usr/local/bin/atrs"]
CMD ["help"]
