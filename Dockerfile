# pamdash in a container: the server, migrated on start (docs/deploy.md). Written on a
# machine without a Docker engine: not built there; tests/test_package.py builds the same
# wheel and runs it from a fresh virtual environment.

# 1. The dashboard: npm packages from the lock, the API's types from the server's OpenAPI
#    schema (dumped by the Python stage below, so the two cannot disagree), the build.
FROM python:3.11-slim AS openapi
WORKDIR /src
COPY requirements.lock pyproject.toml README.md ./
RUN pip install --no-cache-dir -r requirements.lock
COPY pamcore pamcore
COPY hardware hardware
COPY backend backend
COPY frontend/scripts/dump_openapi.py dump_openapi.py
RUN PYTHONPATH=/src python dump_openapi.py > openapi.json

FROM node:20-slim AS dashboard
WORKDIR /frontend
COPY frontend/package.json frontend/package-lock.json ./
RUN npm ci --no-audit --no-fund
COPY frontend/ ./
COPY --from=openapi /src/openapi.json openapi.json
RUN npm run --silent gen:api && npm run --silent build

# 2. The wheel: the Python packages, with the migrations and the built dashboard as
#    package data (pyproject.toml), so that a plain pip install can migrate and serve.
FROM python:3.11-slim AS wheel
WORKDIR /src
RUN pip install --no-cache-dir "hatchling>=1.25"
COPY pyproject.toml README.md LICENSE ./
COPY pamcore pamcore
COPY hardware hardware
COPY backend backend
COPY migrations migrations
COPY --from=dashboard /frontend/dist frontend/dist
RUN pip wheel --no-cache-dir --no-deps --no-build-isolation -w /wheels .

# 3. What ships: the runtime lock (no test or lint tools), the wheel, a user without root.
FROM python:3.11-slim
COPY requirements.lock /tmp/requirements.lock
RUN pip install --no-cache-dir -r /tmp/requirements.lock
COPY --from=wheel /wheels /tmp/wheels
RUN pip install --no-cache-dir --no-deps /tmp/wheels/*.whl && rm -rf /tmp/wheels /tmp/requirements.lock \
    && useradd --system --create-home --uid 10001 pamdash \
    && mkdir /data && chown pamdash /data
USER pamdash
ENV PAMDASH_HOST=0.0.0.0 PAMDASH_DATA_DIR=/data
VOLUME /data
EXPOSE 8000 8001
HEALTHCHECK --interval=10s --timeout=3s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=2)"]
CMD ["sh", "-c", "pamdash db upgrade && pamdash serve"]
