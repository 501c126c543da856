"""Vehicle parameters (SI units) as one dataclass, filled from ``conf/vehicle/*.yaml``."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Tyre:
    """Pacejka magic-formula coefficients for one axle: F_y = D sin(C atan(B a - E (B a - atan(B a))))."""

    B: float = 10.0
    C: float = 1.3
    D: float = 15591.427  # N
    E: float = 0.97


@dataclass
class GgvParams:
    """Velocity-dependent acceleration limits: the ``low`` values up to ``v_switch_mps``, the ``high`` ones from
    ``v_switch_high_mps`` on, linear in between (the TUM ggv table of EDGAR: 11.11 and 12 m/s)."""

    v_switch_mps: float = 11.11
    v_switch_high_mps: float = 12.0
    ax_max_low_mps2: float = 3.0
    ax_max_high_mps2: float = 2.5
    ax_min_low_mps2: float = -4.5
    ax_min_high_mps2: float = -3.5
    ay_max_mps2: float = 5.886


@dataclass
class VehicleParams:
    """Dynamic single-track model parameters; defaults are the EDGAR research van (VW T7 Multivan)."""

    name: str = "edgar"
    m: float = 2520.0  # kg
    I_z: float = 13600.0  # kg m^2
    l_f: float = 1.484  # m, CoG to front axle
    l_r: float = 1.644  # m, CoG to rear axle
    rho: float = 1.225  # kg/m^3, air density
    S: float = 2.9  # m^2, frontal area
    c_d: float = 0.35  # drag coefficient
    g: float = 9.81  # m/s^2
    length: float = 4.973  # m
    width: float = 1.941  # m
    tyre_front: Tyre = field(default_factory=lambda: Tyre(B=10.0, C=1.3, D=15591.427, E=0.97))
    tyre_rear: Tyre = field(default_factory=lambda: Tyre(B=10.0, C=1.6, D=24629.523, E=0.97))
    delta_max: float = 0.61  # rad, |delta_f| bound
    omega_max: float = 0.322  # rad/s, |omega_f| bound
    jerk_min: float = -8.0  # m/s^3
    jerk_max: float = 6.0  # m/s^3
    v_lon_guard: float = 1.0  # m/s, floor of v_lon inside the slip angles
    ggv: GgvParams = field(default_factory=GgvParams)

    @property
    def wheelbase(self) -> float:
        """l_f + l_r in m."""
        return self.l_f + self.l_r

    @property
    def static_axle_loads(self) -> tuple[float, float]:
        """(F_z,f, F_z,r) in N at standstill."""
        w = self.m * self.g / self.wheelbase
        return w * self.l_r, w * self.l_f
