from . import face as face
from . import vision as vision
from ._adm import AdaptiveModel as AdaptiveModel
from ._adm import ConstantField as ConstantField
from ._adm import FalloffField as FalloffField
from ._adm import GridField as GridField
from ._adm import InvalidInput as InvalidInput
from ._adm import IOError as IOError
from ._adm import Mesh as Mesh
from ._adm import Model as Model
from ._adm import Parameter as Parameter
from ._adm import RbmtReport as RbmtReport
from ._adm import TopologyError as TopologyError
from ._adm import VectorField as VectorField
from ._adm import load_model as load_model
from ._adm import rbmt as rbmt
from ._adm import scaled_field as scaled_field
from ._adm import sum_field as sum_field

__version__: str
__all__: list
