# The project image: the worker, the one-shot deploy job and the Dask scheduler and workers.
# The base is the Prefect image of the version pyproject.toml pins (the server runs the same).
FROM prefecthq/prefect:3.9.4-python3.11

WORKDIR /app
COPY pyproject.toml README.md prefect.yaml ./
COPY ballast ./ballast
COPY pipeline ./pipeline
COPY schemas ./schemas
COPY storage ./storage
COPY flows ./flows
RUN pip install --no-cache-dir '.[dask]'

# figures and MCAP archives of an s3:// store go to this volume
ENV BALLAST_FILES=/data/files
