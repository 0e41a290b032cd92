#!/usr/bin/env bash
# Install (if needed) and start a local PostgreSQL server with a database for the tuning tests, then
# print the URL the tests read from SB3_MAXENT_TEST_POSTGRES_URL. Needs root (apt-get) on Debian/Ubuntu.
set -euo pipefail
if ! ls /usr/lib/postgresql/*/bin/postgres >/dev/null 2>&1; then
    apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >&2
fi
version=$(ls /usr/lib/postgresql | sort -V | tail -1)
if ! pg_lsclusters -h | grep -q "^${version} main"; then
    pg_createcluster "${version}" main >&2
fi
pg_ctlcluster "${version}" main start >&2 || true   # already running is fine
for _ in $(seq 30); do pg_isready -q && break; sleep 1; done
pg_isready >&2
su postgres -c "psql -qtAc \"SELECT 1 FROM pg_roles WHERE rolname='sb3_maxent'\"" | grep -q 1 \
    || su postgres -c "psql -qc \"CREATE ROLE sb3_maxent LOGIN PASSWORD 'sb3-maxent-test'\"" >&2
su postgres -c "psql -qtAc \"SELECT 1 FROM pg_database WHERE datname='sb3_maxent_test'\"" | grep -q 1 \
    || su postgres -c "createdb -O sb3_maxent sb3_maxent_test" >&2
echo "postgresql+psycopg2://sb3_maxent:sb3-maxent-test@localhost:5432/sb3_maxent_test"
