# The app and PostgreSQL (docs/deploy.md). Not run on the development machines, which
# have no Docker engine. The first start prints the admin's password: docker compose logs app
services:
  db:
    image: postgres:16
    environment:
      POSTGRES_DB: pamdash
      POSTGRES_USER: pamdash
      POSTGRES_PASSWORD: ${PAMDASH_DB_PASSWORD:?set PAMDASH_DB_PASSWORD}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "pamdash"]
      interval: 2s
      retries: 30
  app:
    build: .
    # The control loop asks for real-time scheduling (SCHED_FIFO); without this capability
    # the kernel refuses and the loop runs at normal priority (docs/deploy.md).
    cap_add: [SYS_NICE]
    depends_on:
      db:
        condition: service_healthy
    environment:
      DATABASE_URL: postgresql+psycopg://pamdash:${PAMDASH_DB_PASSWORD}@db:5432/pamdash
    ports:
      - "127.0.0.1:8000:8000"
      - "127.0.0.1:8001:8001" # the emergency stop's line (docs/api.md)
    volumes:
      - appdata:/data
volumes:
  pgdata:
  appdata:
