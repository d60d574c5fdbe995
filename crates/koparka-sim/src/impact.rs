//! The impact map (docs/model.md §6): Newton's restitution along the contact normal, the impulse into the deflection rates, and the start of holding contacts.

use super::dynamics::{Hold, MAX_HOLDS, normal_row};
use super::factor::Factor;
use super::mechanism::Mechanism;
use super::{ImpactEvent, SimError, Simulation};

impl<const N: usize, M: Mechanism<N>> Simulation<'_, N, M> {
    /// Applies the impact with obstacle `i` at the current instant. `None` when the edge is not
    /// approaching (it touched while leaving): then there is no impulse, but under `all` the
    /// contact starts to hold and under `first` the obstacle is done.
    pub(super) fn impact(&mut self, i: usize) -> Result<Option<ImpactEvent>, SimError> {
        let mech = &self.system.mech;
        let kin = mech.kinematics(&self.y.q);
        let edge = self.place(&kin);
        let Some(c) = self.edge.contact_for_report(&edge, &self.model.obstacles[i])? else {
            return Ok(None);
        };
        let hold = Hold::at(i, &c, &edge);
        // J_p at the point of the edge's axis the contact is measured from, the full 3D normal.
        let g = normal_row(&mech.edge_jacobian(&kin, hold.point0), c.normal);
        let vn = g.dot(&self.y.qd);
        let settings = self.model.contact;
        let holds_next = self.strikes_all() && -vn < settings.rest_speed_m_per_s && self.holds.len() < MAX_HOLDS;
        if !self.strikes_all() {
            self.retired[i] = true;
        }
        let mut event = None;
        // An approach strikes; touching without approaching (a graze at the rest speed) gives no
        // impulse, but the hold that starts there is reported like any strike's, so that its
        // release has a beginning.
        let approaching = vn < 0.0;
        if approaching || holds_next {
            let m = mech.mass_matrix(&kin);
            let chol = Factor::new(&m).ok_or(SimError::MassMatrix { t_s: self.t })?;
            let minv_g = chol.solve(&g);
            let m_eff = 1.0 / g.dot(&minv_g);
            let k = if holds_next { 0.0 } else { settings.restitution };
            let (impulse, energy_lost) =
                if approaching { (-(1.0 + k) * m_eff * vn, 0.5 * (1.0 - k * k) * m_eff * vn * vn) } else { (0.0, 0.0) };
            let qd_before = self.y.qd;
            // The per-link rates as today; the jump of every coordinate beside them.
            let base = self.model.machine.base_dof();
            let kinetic_before = 0.5 * qd_before.dot(&(m * qd_before));
            if approaching {
                self.y.qd += minv_g * impulse;
            }
            let kinetic_after = 0.5 * self.y.qd.dot(&(m * self.y.qd));
            self.impact_loss_j += energy_lost;
            event = Some(ImpactEvent {
                t_s: self.t,
                obstacle: i,
                point_m: c.point,
                normal: c.normal,
                gap_m: c.gap_m,
                vn_before_m_per_s: vn,
                vn_after_m_per_s: g.dot(&self.y.qd),
                restitution: k,
                effective_mass_kg: m_eff,
                impulse_n_s: impulse,
                energy_lost_j: energy_lost,
                kinetic_before_j: kinetic_before,
                kinetic_after_j: kinetic_after,
                qd_before: qd_before.as_slice()[base..].to_vec(),
                qd_after: self.y.qd.as_slice()[base..].to_vec(),
                coordinate_rate_jump: (self.y.qd - qd_before).as_slice().to_vec(),
                holds: holds_next,
            });
        }
        if holds_next {
            self.holds.push(hold);
        }
        self.here_valid = false;
        self.refresh_gaps(&edge)?;
        Ok(event)
    }
}
