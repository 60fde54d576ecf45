//! The paper's nominal scenario (docs/model.md#12-default-scenario): the proposed TBLF controller
//! for 60 s, with a trace, printed as a short report. Run with
//! `cargo run --release --example paper_nominal [preset]`.

use auvmc::scenario::{paper_instance, paper_setup};
use auvmc::sim::simulate;

fn main() {
    let preset = std::env::args().nth(1).unwrap_or_else(|| "tblf".into());
    let setup = paper_setup(&preset);
    let inst = paper_instance();
    let (out, trace) = simulate(&setup, &inst, Some(100));
    println!(
        "controller {preset}: status {} at t_end {:.2} s, event {:?}",
        out.status.name(),
        out.t_end_s,
        out.event_time_s
    );
    for (name, c) in ["rho_e", "theta_e", "psi_e"].iter().zip(&out.channels) {
        println!(
            "  {name:8} settle {:?} s  peak|z|/beta {:.3}  first violation {:?}  IAE {:.3}",
            c.settling_time_s, c.peak_ratio, c.first_violation_s, c.iae
        );
    }
    for (name, i) in ["tau_u", "tau_q", "tau_r"].iter().zip(&out.inputs) {
        println!("  {name:8} peak {:.3}  rms {:.3}", i.peak_abs, i.rms);
    }
    println!("  min rho_e {:.4} m", out.min_rho_e_m);
    println!("t      x       y       z      theta   psi     u       q       r      rho_e  theta_e psi_e  tau_u    tau_q    tau_r   lam_rho h_rho");
    for r in trace.unwrap() {
        let s = r.state;
        println!(
            "{:5.1} {:7.2} {:7.2} {:7.2} {:7.3} {:7.3} {:7.3} {:7.3} {:7.3} {:6.3} {:7.3} {:6.3} {:8.2} {:8.2} {:8.2} {:7.3} {:7.3}",
            r.t, s[0], s[1], s[2], s[3], s[4], s[5], s[8], s[9], r.errors[0], r.errors[1], r.errors[2], r.tau[0], r.tau[1], r.tau[2], s[13], s[16]
        );
    }
}
