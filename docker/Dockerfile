# Linkage Studio: the linkaged design service in a Debian 12 image.
# Build:  docker build -f docker/Dockerfile -t linkage-studio .
# Run:    docker compose -f docker/compose.yaml up
# The build stage installs docker/packages.txt's "build" packages and runs the same
# `make install` as a host install; the runtime stage has only the "runtime" packages.

FROM debian:12 AS build
COPY docker/packages.txt /tmp/packages.txt
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      $(awk '!/^#/ && $1 == "build" { print $2 }' /tmp/packages.txt) \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN make install PREFIX=/opt/linkage DESTDIR=/stage

FROM debian:12-slim
COPY docker/packages.txt /tmp/packages.txt
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      $(awk '!/^#/ && $1 == "runtime" { print $2 }' /tmp/packages.txt) \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --home-dir /var/lib/linkage --create-home --shell /usr/sbin/nologin linkage
COPY --from=build /stage/opt/linkage /opt/linkage
USER linkage
VOLUME /var/lib/linkage
ENV LINKAGED_BIND=0.0.0.0 \
    LINKAGED_PORT=8080 \
    LINKAGED_DB=/var/lib/linkage/linkage.db \
    LINKAGED_WEB=/opt/linkage/share/linkage/web \
    LINKAGED_MIGRATIONS=/opt/linkage/share/linkage/migrations \
    OPENBLAS_NUM_THREADS=1
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=3s --start-period=10s \
  CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["/opt/linkage/bin/linkaged"]
