// Reads harness output from stdin and compares src/cloud/svd.rs against Eigen.
#[path = "../../src/cloud/svd.rs"]
mod emu;
use std::io::Read;

fn main() {
    let mut s = String::new();
    std::io::stdin().read_to_string(&mut s).unwrap();
    let names = ["gauss", "sphere", "torus", "plane", "eqnorm", "zerorow", "dupcol", "integer", "rank<=1", "grid"];
    let mut cnt = [0usize; 10];
    let mut worst = [0.0f64; 10];
    let mut bad = [0usize; 10];
    let mut signbad = [0usize; 10];
    let mut exact = [0usize; 10];
    let (mut total, mut wt) = (0usize, 0.0f64);
    for (ln, line) in s.lines().enumerate() {
        let v: Vec<&str> = line.split_whitespace().collect();
        if v.is_empty() {
            continue;
        }
        let cls: usize = v[0].parse().unwrap();
        let k: usize = v[1].parse().unwrap();
        let f: Vec<f64> = v[2..].iter().map(|x| x.parse::<f64>().unwrap()).collect();
        assert_eq!(f.len(), 3 * k + 3);
        let m: Vec<[f64; 3]> = (0..k).map(|j| [f[3 * j], f[3 * j + 1], f[3 * j + 2]]).collect();
        let e = [f[3 * k], f[3 * k + 1], f[3 * k + 2]];
        let r = emu::eigen_jacobi_svd_u2(&m);
        let d = (0..3).map(|i| (r[i] - e[i]).abs()).fold(0.0, f64::max);
        let dot: f64 = (0..3).map(|i| r[i] * e[i]).sum();
        cnt[cls] += 1;
        total += 1;
        if (0..3).all(|i| r[i].to_bits() == e[i].to_bits()) {
            exact[cls] += 1;
        }
        if d > worst[cls] {
            worst[cls] = d;
        }
        if d > wt {
            wt = d;
        }
        if d > 1e-12 {
            bad[cls] += 1;
            if bad[cls] <= 3 {
                eprintln!("line {} cls {} k {}: eigen {:?} emu {:?} diff {:e}", ln + 1, names[cls], k, e, r, d);
            }
        }
        if dot <= 0.0 {
            signbad[cls] += 1;
        }
    }
    for c in 0..10 {
        println!(
            "{:8} cases {:6} bit-identical {:6} worst {:.3e} diff>1e-12 {} sign-flips {}",
            names[c], cnt[c], exact[c], worst[c], bad[c], signbad[c]
        );
    }
    println!("TOTAL {} cases, worst diff {:.3e}", total, wt);
}
