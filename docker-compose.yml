# The ballast stack: Postgres, the Prefect server, MinIO (the results store, s3://), a bucket
# init job, a one-shot deploy job, a process worker from the project image, and (profile
# "dask") a Dask scheduler and workers. Secrets come from .env (see .env.example); none here.
# Without Docker, flows/local_stack.py starts the same services from packages, one to one.
#   cp .env.example .env   # set the passwords
#   docker compose up -d                  # threads in the worker
#   docker compose --profile dask up -d   # with BALLAST_DASK_ADDRESS=tcp://dask-scheduler:8786
# See docs/operations.md.

name: ballast

x-prefect-client: &prefect-client
  PREFECT_API_URL: http://prefect-server:4200/api
  PREFECT_SERVER_ANALYTICS_ENABLED: "false"

x-store: &store
  BALLAST_STORE: s3://${BALLAST_BUCKET:-ballast}/store
  # task results (the content-hash caches) where the worker and the Dask workers all see them
  PREFECT_LOCAL_STORAGE_PATH: /data/files/prefect-results
  BALLAST_CAMPAIGNS: /data/campaigns
  AWS_ENDPOINT_URL: http://minio:9000
  AWS_ACCESS_KEY_ID: ${MINIO_ROOT_USER:?set MINIO_ROOT_USER in .env}
  AWS_SECRET_ACCESS_KEY: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD in .env}
  AWS_REGION: us-east-1

services:
  postgres:
    image: postgres:16-alpine
    environment:
      POSTGRES_USER: ${POSTGRES_USER:-prefect}
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}
      POSTGRES_DB: ${POSTGRES_DB:-prefect}
    volumes:
      - postgres:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U $${POSTGRES_USER} -d $${POSTGRES_DB}"]
      interval: 5s
      timeout: 5s
      retries: 10
    restart: unless-stopped

  prefect-server:
    image: prefecthq/prefect:3.9.4-python3.11
    command: ["prefect", "server", "start", "--host", "0.0.0.0", "--port", "4200"]
    environment:
      PREFECT_API_DATABASE_CONNECTION_URL: postgresql+asyncpg://${POSTGRES_USER:-prefect}:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}@postgres:5432/${POSTGRES_DB:-prefect}
      PREFECT_SERVER_ANALYTICS_ENABLED: "false"
      PREFECT_UI_API_URL: http://localhost:4200/api
    ports:
      - "127.0.0.1:4200:4200"
    depends_on:
      postgres:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request as u; u.urlopen('http://localhost:4200/api/health', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 12
      start_period: 20s
    restart: unless-stopped

  minio:
    image: minio/minio:RELEASE.2025-04-22T22-12-26Z
    command: ["server", "/data", "--console-address", ":9001"]
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:?set MINIO_ROOT_USER in .env}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD in .env}
    ports:
      - "127.0.0.1:9000:9000"
      - "127.0.0.1:9001:9001"
    volumes:
      - minio:/data
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      timeout: 5s
      retries: 12
    restart: unless-stopped

  minio-init:
    image: minio/mc:RELEASE.2025-04-16T18-13-26Z
    entrypoint: ["/bin/sh", "-c"]
    command:
      - mc alias set local http://minio:9000 "$${MINIO_ROOT_USER}" "$${MINIO_ROOT_PASSWORD}" && mc mb --ignore-existing "local/$${BALLAST_BUCKET}"
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:?set MINIO_ROOT_USER in .env}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD in .env}
      BALLAST_BUCKET: ${BALLAST_BUCKET:-ballast}
    depends_on:
      minio:
        condition: service_healthy
    restart: "no"

  deploy:
    build: .
    image: ballast:latest
    command:
      - /bin/sh
      - -c
      - prefect work-pool create ballast-process --type process --overwrite && prefect --no-prompt deploy --all
    working_dir: /app
    environment:
      <<: *prefect-client
      BALLAST_CAMPAIGNS: /data/campaigns  # the watched folder prefect.yaml's watch deploys
    depends_on:
      prefect-server:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "prefect", "version"]
      interval: 30s
      timeout: 10s
      retries: 3
    restart: "no"

  worker:
    image: ballast:latest
    command: ["prefect", "worker", "start", "--pool", "ballast-process", "--with-healthcheck"]
    working_dir: /app
    environment:
      <<: [*prefect-client, *store]
      BALLAST_DASK_ADDRESS: ${BALLAST_DASK_ADDRESS:-}
      PREFECT_WORKER_WEBSERVER_HOST: 0.0.0.0
      PREFECT_WORKER_WEBSERVER_PORT: "8080"
    volumes:
      - ${BALLAST_CAMPAIGNS:-./campaigns}:/data/campaigns:ro
      - files:/data/files
    depends_on:
      deploy:
        condition: service_completed_successfully
      minio-init:
        condition: service_completed_successfully
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request as u; u.urlopen('http://localhost:8080/health', timeout=3)"]
      interval: 15s
      timeout: 5s
      retries: 5
      start_period: 20s
    restart: unless-stopped

  dask-scheduler:
    image: ballast:latest
    profiles: ["dask"]
    command: ["dask", "scheduler", "--port", "8786", "--dashboard-address", ":8787"]
    ports:
      - "127.0.0.1:8786:8786"
      - "127.0.0.1:8787:8787"
    depends_on:
      deploy:
        condition: service_completed_successfully
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request as u; u.urlopen('http://localhost:8787/health', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 6
    restart: unless-stopped

  dask-worker:
    image: ballast:latest
    profiles: ["dask"]
    command: ["dask", "worker", "tcp://dask-scheduler:8786", "--nthreads", "1", "--dashboard-address", ":8790"]
    environment:
      <<: [*prefect-client, *store]
      OMP_NUM_THREADS: "1"
    volumes:
      - ${BALLAST_CAMPAIGNS:-./campaigns}:/data/campaigns:ro
      - files:/data/files
    deploy:
      replicas: ${DASK_WORKERS:-2}
    depends_on:
      dask-scheduler:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request as u; u.urlopen('http://localhost:8790/health', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 6
    restart: unless-stopped

volumes:
  postgres:
  minio:
  files:
