# One-command deployment: docker compose -f docker/compose.yaml up -d
services:
  linkaged:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: linkage-studio
    ports:
      - "8080:8080"
    volumes:
      - linkage-data:/var/lib/linkage
    environment:
      LINKAGED_WORKERS: "2"
    restart: unless-stopped
    stop_grace_period: 30s
volumes:
  linkage-data:
