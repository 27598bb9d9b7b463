"""Names and slices of the configuration q, reduced velocity v, state x and input u.

Mobile base (nq = 5 + N + Σn_i, nv = 2 + N + Σn_i; eq. 2.6, 2.13)::

    q = [X_F, Y_F, phi, theta_r, theta_l, theta_1..theta_N, qf_1_1..qf_N_nN]
    v = [dtheta_r, dtheta_l, dtheta_1..dtheta_N, dqf_1_1..dqf_N_nN]
    u = [tau_r, tau_l, tau_1..tau_N]

Fixed base (nq = nv = N + Σn_i)::

    q = [theta_1..theta_N, qf_...],  v = dq/dt,  u = [tau_1..tau_N]

x = [q, v] (nx = nq + nv). ``qf_i_k`` is mode k of link i (1-based in names).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["StateLayout"]


@dataclass(frozen=True)
class StateLayout:
    """Sizes, names and index ranges of q, v, x and u."""

    fixed_base: bool
    n_links: int
    n_modes: tuple[int, ...]

    # sizes -------------------------------------------------------------
    @property
    def n_flex(self) -> int:
        """Σ n_i, the number of flexible coordinates."""
        return sum(self.n_modes)

    @property
    def n_base(self) -> int:
        """Base pose entries of q (0 or 3: X_F, Y_F, phi)."""
        return 0 if self.fixed_base else 3

    @property
    def n_wheels(self) -> int:
        """Wheel angles in q and rates in v (0 or 2)."""
        return 0 if self.fixed_base else 2

    @property
    def nq(self) -> int:
        return self.n_base + self.n_wheels + self.n_links + self.n_flex

    @property
    def nv(self) -> int:
        return self.n_wheels + self.n_links + self.n_flex

    @property
    def nx(self) -> int:
        return self.nq + self.nv

    @property
    def nu(self) -> int:
        return self.n_wheels + self.n_links

    # slices of q -------------------------------------------------------
    @property
    def q_wheels(self) -> slice:
        return slice(self.n_base, self.n_base + self.n_wheels)

    @property
    def q_joints(self) -> slice:
        start = self.n_base + self.n_wheels
        return slice(start, start + self.n_links)

    @property
    def q_flex(self) -> slice:
        start = self.n_base + self.n_wheels + self.n_links
        return slice(start, start + self.n_flex)

    def q_link_flex(self, i: int) -> slice:
        """Flexible coordinates of link ``i`` (0-based) within q."""
        start = self.q_flex.start + sum(self.n_modes[:i])
        return slice(start, start + self.n_modes[i])

    # slices of v -------------------------------------------------------
    @property
    def v_actuated(self) -> slice:
        """Wheel and joint rates: the entries of v that u drives."""
        return slice(0, self.nu)

    @property
    def v_joints(self) -> slice:
        return slice(self.n_wheels, self.n_wheels + self.n_links)

    @property
    def v_flex(self) -> slice:
        return slice(self.nu, self.nv)

    # slices of x -------------------------------------------------------
    @property
    def x_actuated_speeds(self) -> slice:
        """omega, each actuator's own speed (wheel and joint rates) within x, in the order of u (eq. 3.6)."""
        return slice(self.nq + self.v_actuated.start, self.nq + self.v_actuated.stop)

    # names -------------------------------------------------------------
    @property
    def flex_names(self) -> list[str]:
        return [f"qf_{i + 1}_{k + 1}" for i, n in enumerate(self.n_modes) for k in range(n)]

    @property
    def q_names(self) -> list[str]:
        base = [] if self.fixed_base else ["X_F", "Y_F", "phi", "theta_r", "theta_l"]
        joints = [f"theta_{i + 1}" for i in range(self.n_links)]
        return base + joints + self.flex_names

    @property
    def v_names(self) -> list[str]:
        wheels = [] if self.fixed_base else ["dtheta_r", "dtheta_l"]
        joints = [f"dtheta_{i + 1}" for i in range(self.n_links)]
        return wheels + joints + ["d" + name for name in self.flex_names]

    @property
    def x_names(self) -> list[str]:
        return self.q_names + self.v_names

    @property
    def u_names(self) -> list[str]:
        wheels = [] if self.fixed_base else ["tau_r", "tau_l"]
        return wheels + [f"tau_{i + 1}" for i in range(self.n_links)]

    def q_units(self) -> list[str]:
        """SI unit of each entry of q."""
        base = [] if self.fixed_base else ["m", "m", "rad", "rad", "rad"]
        return base + ["rad"] * self.n_links + ["m"] * self.n_flex

    def v_units(self) -> list[str]:
        """SI unit of each entry of v."""
        wheels = [] if self.fixed_base else ["rad/s", "rad/s"]
        return wheels + ["rad/s"] * self.n_links + ["m/s"] * self.n_flex
