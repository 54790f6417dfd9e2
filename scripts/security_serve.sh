# serve.sh DIR PORT: a fresh SQLite Attune from DIR with user alice, on 127.0.0.1:PORT
# (DIR's own .venv, or the Python in $PYTHON)
set -e
dir=$1; port=$2; data=$(mktemp -d)
cd $dir
python=${PYTHON:-$dir/.venv/bin/python}
export ATTUNE_DATA_DIR=$data ATTUNE_COOKIE_SECURE=false
$python -c "
from app.migrate import upgrade; from app.settings import Settings
from app.db import make_engine, make_sessionmaker; from app.accounts import service
s=Settings(); upgrade(s.resolved_database_url)
e=make_engine(s.resolved_database_url)
with make_sessionmaker(e)() as db, db.begin(): service.create_clinician(db, username='alice', password='correct-horse-battery', role='clinician')
"
exec $python -m uvicorn --factory app.main:app_from_environment --host 127.0.0.1 --port $port --log-level warning
