import sys

from sims.laws import law_files, load_laws
from sims.parameters import ConfigError

# The laws first: the modules the commands import derive their tables when imported.
try:
    load_laws(law_files(None))
except ConfigError as error:
    print(f"error: {error}", file=sys.stderr)
    sys.exit(2)

from sims.cli.main import main  # noqa: E402 - after the laws

sys.exit(main())
