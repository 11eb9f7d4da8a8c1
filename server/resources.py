"""Where the service's shipped files live (models, scenarios, the web pages)."""

from pathlib import Path

SERVER_DIR = Path(__file__).resolve().parent
#: Shipped terrain and image-quality models.
MODELS_DIR = SERVER_DIR / "models"
#: Shipped scenarios (world + timed faults and pushes).
SCENARIOS_DIR = SERVER_DIR / "scenarios"
#: Shipped settings files (``hexroad --config seed.toml``: the seed's own configuration).
CONFIGS_DIR = SERVER_DIR / "configs"
#: The static pages the REST service serves (web/static).
STATIC_DIR = SERVER_DIR.parent / "web" / "static"
