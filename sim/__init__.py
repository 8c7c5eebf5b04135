"""The USAR simulator: scenes, a simulated robot in them, and its sensors (numpy only)."""

from sim.coverage import Coverage as Coverage
from sim.coverage import measure_coverage as measure_coverage
from sim.errors import SceneFormatError as SceneFormatError
from sim.errors import SceneGenerationError as SceneGenerationError
from sim.errors import SimError as SimError
from sim.errors import WorldError as WorldError
from sim.generator import GeneratorConfig as GeneratorConfig
from sim.generator import generate_scene as generate_scene
from sim.generator import generate_scenes as generate_scenes
from sim.geometry import Heading as Heading
from sim.geometry import Pose as Pose
from sim.scene import CellKind as CellKind
from sim.scene import Scene as Scene
from sim.scene_io import SHIPPED_SCENES as SHIPPED_SCENES
from sim.scene_io import format_scene as format_scene
from sim.scene_io import load_scene as load_scene
from sim.scene_io import parse_scene as parse_scene
from sim.scene_io import resolve_scene as resolve_scene
from sim.scene_io import save_scene as save_scene
from sim.scene_io import shipped_scene_path as shipped_scene_path
from sim.world import DEFAULT_STUCK_PROBABILITY as DEFAULT_STUCK_PROBABILITY
from sim.world import Move as Move
from sim.world import Outcome as Outcome
from sim.world import StepResult as StepResult
from sim.world import World as World
