import os
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

from ._adm import Detector as Detector
from ._adm import Tracker as Tracker
from ._adm import FitResult as FitResult
from ._adm import LandmarkModel as LandmarkModel
from ._adm import Landmarks as Landmarks
from ._adm import Model

_Path = Union[str, os.PathLike]
_ModelArg = Union[str, os.PathLike, Model, LandmarkModel]

def detect(path: _Path) -> Landmarks: ...
def landmark_model(model: _ModelArg = "pca") -> LandmarkModel: ...
def fit(landmarks: Union[Landmarks, _Path], model: _ModelArg = "pca", free: str = "pose,camera,expression,identity",
        **options: Any) -> FitResult: ...
def synthesize(model: _ModelArg = "pca", seed: int = 0, **options: Any) -> Tuple[Landmarks, Dict[str, Any]]: ...
THROUGHPUT_CONFIG: Dict[str, Any]
def local_cluster(n_workers: Optional[int] = None, **kwargs: Any) -> Any: ...
def fit_many(paths: Iterable[_Path], client: Any = None, model: str = "pca",
             free: str = "pose,camera,expression,identity", chunk_size: Optional[int] = None,
             as_dataframe: bool = True, malloc_threshold: Optional[int] = 4 << 20, **options: Any) -> Any: ...

def tracker(model: _ModelArg = "pca", **options: Any) -> Tracker: ...
def track(frames: Iterable[Any], times: Optional[Sequence[float]] = None, model: _ModelArg = "pca", fps: float = 30.0,
          **options: Any) -> List[Dict[str, Any]]: ...
