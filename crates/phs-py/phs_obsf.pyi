"""Type stubs of phs_obsf (the extension module built from crates/phs-py)."""

import os
import pathlib
from typing import Any, Dict, List, Literal, Optional, Sequence, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

_Path = Union[str, "os.PathLike[str]"]
_Param = Union[float, ArrayLike]
_Solver = Literal["clarabel", "structured"]
_Matrix = NDArray[np.float64]
_Eigenvalues = NDArray[np.complex128]

class Error(Exception): ...
class ShapeError(Error, ValueError): ...
class NonFiniteError(Error, ValueError): ...
class InputTypeError(Error, TypeError): ...
class ModelError(Error, ValueError): ...
class ParameterError(Error, ValueError): ...
class ConfigError(Error, ValueError): ...

class Infeasible(Error):
    problem: Optional[str]
    status: Optional[str]
    max_margin: Optional[float]
    def __init__(
        self,
        message: str,
        problem: Optional[str] = None,
        status: Optional[str] = None,
        max_margin: Optional[float] = None,
    ) -> None: ...

class CertificateError(Error):
    failures: List[str]
    def __init__(self, message: str, failures: Sequence[str] = ()) -> None: ...

class SolverError(Error): ...

class DesignError(Error):
    failed: Dict[str, str]
    designs: Dict[str, "Controller"]
    def __init__(
        self,
        message: str,
        failed: Optional[Dict[str, str]] = None,
        designs: Optional[Dict[str, "Controller"]] = None,
    ) -> None: ...

class SimulationError(Error): ...

class LinearPhs:
    def __init__(
        self,
        J: ArrayLike,
        R: ArrayLike,
        Q: ArrayLike,
        B: ArrayLike,
        *,
        Dc: Optional[_Param] = None,
    ) -> None: ...
    @staticmethod
    def from_config(config: Union[_Path, "Config"]) -> "LinearPhs": ...
    @property
    def n(self) -> int: ...
    @property
    def m(self) -> int: ...
    @property
    def J(self) -> _Matrix: ...
    @property
    def R(self) -> _Matrix: ...
    @property
    def Q(self) -> _Matrix: ...
    @property
    def B(self) -> _Matrix: ...
    @property
    def A(self) -> _Matrix: ...
    @property
    def C(self) -> _Matrix: ...
    @property
    def Dc(self) -> Optional[_Matrix]: ...
    @property
    def outputs(self) -> Dict[str, _Matrix]: ...
    def hamiltonian(self, x: ArrayLike) -> float: ...
    def to_statespace(self) -> Any: ...

class Config:
    def __init__(self, path: _Path) -> None: ...
    @staticmethod
    def from_toml(text: str, path: Optional[_Path] = None) -> "Config": ...
    @staticmethod
    def from_dict(tables: Dict[str, Any], path: Optional[_Path] = None) -> "Config": ...
    @property
    def name(self) -> str: ...
    @property
    def path(self) -> pathlib.Path: ...
    @property
    def toml(self) -> str: ...
    @property
    def plant(self) -> LinearPhs: ...
    @property
    def nonlinear(self) -> bool: ...
    @property
    def equilibrium(self) -> Optional[Dict[str, Any]]: ...

class ObserverGain:
    @property
    def L(self) -> _Matrix: ...
    @property
    def E(self) -> _Eigenvalues: ...
    @property
    def Dc(self) -> _Matrix: ...
    @property
    def method(self) -> str: ...
    @property
    def P(self) -> Optional[_Matrix]: ...
    @property
    def dual(self) -> Optional[Dict[str, Any]]: ...
    @property
    def certificate(self) -> Dict[str, Any]: ...
    @property
    def solver(self) -> Optional[Dict[str, Any]]: ...

class ClosedLoop:
    @property
    def A(self) -> _Matrix: ...
    def poles(self) -> _Eigenvalues: ...
    def to_statespace(self) -> Any: ...

class Controller:
    @property
    def K(self) -> _Matrix: ...
    @property
    def L(self) -> _Matrix: ...
    @property
    def Jc(self) -> _Matrix: ...
    @property
    def Rc(self) -> _Matrix: ...
    @property
    def Qc(self) -> _Matrix: ...
    @property
    def Bc(self) -> _Matrix: ...
    @property
    def Dc(self) -> _Matrix: ...
    @property
    def Ac(self) -> _Matrix: ...
    @property
    def E(self) -> _Eigenvalues: ...
    @property
    def E_observer(self) -> _Eigenvalues: ...
    @property
    def method(self) -> str: ...
    @property
    def alpha(self) -> Optional[float]: ...
    @property
    def certificate(self) -> Dict[str, Any]: ...
    @property
    def solver(self) -> Dict[str, Any]: ...
    @property
    def record(self) -> Optional[Dict[str, Any]]: ...
    def closed_loop(self) -> ClosedLoop: ...
    def to_statespace(self) -> Any: ...

def observer_lmi(
    plant: LinearPhs,
    *,
    Lambda1: _Param,
    Lambda2: _Param,
    Xi1: _Param,
    Xi2: _Param,
    gamma: float,
    Dc: Optional[_Param] = None,
    Bperp: Optional[ArrayLike] = None,
    solver: _Solver = "clarabel",
) -> ObserverGain: ...
def observer_lqe(
    plant: LinearPhs,
    *,
    Qbar: _Param,
    Rbar: _Param,
    Nbar: Optional[_Param] = None,
    Dc: Optional[_Param] = None,
) -> ObserverGain: ...
def observer_place(
    plant: LinearPhs,
    poles: ArrayLike,
    *,
    Dc: Optional[_Param] = None,
    max_iter: Optional[int] = None,
    rtol: Optional[float] = None,
    pole_tol: Optional[float] = None,
) -> ObserverGain: ...
def feedback_lmi(
    plant: LinearPhs,
    L: Union[ArrayLike, ObserverGain],
    *,
    Gamma1: _Param,
    Gamma2: _Param,
    Delta1: _Param,
    Delta2: _Param,
    Dc: Optional[_Param] = None,
    solver: _Solver = "clarabel",
) -> Controller: ...
def feedback_constructive(
    plant: LinearPhs,
    L: Union[ArrayLike, ObserverGain],
    *,
    Gamma1: _Param,
    Gamma2: _Param,
    Delta1: _Param,
    Delta2: _Param,
    Dc: Optional[_Param] = None,
    alpha: Union[Literal["geometric", "midpoint"], float] = "geometric",
) -> Controller: ...
def design(
    config: Union[_Path, Config], names: Optional[Sequence[str]] = None
) -> Dict[str, Controller]: ...
def simulate(
    model: Union[LinearPhs, Config, _Path],
    controller: Optional[Controller] = None,
    *,
    x0: Optional[ArrayLike] = None,
    t: Optional[ArrayLike] = None,
    xhat0: Optional[ArrayLike] = None,
    dt: Optional[float] = None,
    settle_signal: Optional[str] = None,
    settle_band: Optional[float] = None,
    settle_target: Optional[float] = None,
    design: Optional[Union[_Path, Dict[str, Controller]]] = None,
    scenarios: Optional[Sequence[str]] = None,
) -> Dict[str, Any]: ...
def sweep(
    config: Union[_Path, Config],
    param: Optional[str] = None,
    values: Optional[Sequence[float]] = None,
    *,
    name: Optional[str] = None,
    scenario: Optional[str] = None,
    jobs: int = 1,
    out: Optional[_Path] = None,
) -> List[Dict[str, Any]]: ...
