use samd_opt::input::Problem;
use samd_opt::model::BearingTreatment;
use faer::Mat;
fn main() {
    let p = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    for refine in [4, 8] {
        let b = p.with_refine(refine).build().unwrap();
        let m = b.model.assemble(BearingTreatment::Linear);
        let n = m.M.nrows();
        let llt = m.M.llt(faer::Side::Lower).unwrap();
        let l = llt.L();
        let mut x = m.K.clone();
        l.solve_lower_triangular_in_place(x.as_mut());
        let mut s = x.transpose().to_owned();
        l.solve_lower_triangular_in_place(s.as_mut());
        let asym = (0..n).flat_map(|i| (0..n).map(move |j| (i,j))).map(|(i,j)| (s[(i,j)]-s[(j,i)]).abs()).fold(0.0f64, f64::max);
        let s = Mat::<f64>::from_fn(n, n, |i, j| 0.5 * (s[(i, j)] + s[(j, i)]));
        let e = s.self_adjoint_eigen(faer::Side::Lower).unwrap();
        let ev: Vec<f64> = (0..6).map(|k| e.S()[k]).collect();
        let mut ev2: Vec<f64> = s.eigenvalues().unwrap().iter().map(|c| c.re).collect(); ev2.sort_by(f64::total_cmp);
        let evs = s.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
        println!("{refine} asym {asym:e} max {:e} sa {:?}\n nonsym {:?}\n sa-values {:?}", e.S()[n-1], ev.iter().map(|w| w.sqrt()/6.283).collect::<Vec<_>>(), ev2[..6].iter().map(|w| w.sqrt()/6.283).collect::<Vec<_>>(), evs[..6].iter().map(|w| w.sqrt()/6.283).collect::<Vec<_>>());
        // residual
        for k in 0..3 { let v = e.U().col(k); let r = &s * v - v * e.S()[k]; println!("res {k} {:e}", r.norm_l2()); }
    }
}
