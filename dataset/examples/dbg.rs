use mocap_dataset::*;
use mocap_io::Bvh;
use mocap_skeleton::*;
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let ratios: Vec<f64> = std::env::args()
        .skip(2)
        .map(|a| a.parse().unwrap())
        .collect();
    let bvh = Bvh::read_file(&path).unwrap();
    let fs = Skeleton::from_bvh(&bvh, 1.0).unwrap();
    let map = JointMap::guess(&fs).unwrap();
    let motion = Motion::from_bvh(&bvh, map.unit_for(&fs))
        .unwrap()
        .resample(60.0);
    let positions = map
        .resolve(motion.skeleton())
        .unwrap()
        .motion_positions(&motion);
    let reference = Body::reference();
    let n = normalize(&positions, &reference, &[1.0; JOINT_COUNT], fitting_ik()).unwrap();
    let contacts = foot_contacts(&n.positions);
    let r = augment(
        &n.motion,
        &contacts,
        &reference,
        &symmetric_ratios(ratios[0], ratios[1], ratios[2]),
        leg_ik(),
    );
    for t in 0..r.positions.len() - 1 {
        for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
            let d = r.positions[t + 1][j] - r.positions[t][j];
            let s = d.x.hypot(d.z);
            if contacts[t][k] && contacts[t + 1][k] && s > 0.5 {
                let rep = r.leg_reports.iter().find(|(f, _)| *f == t + 1).map(|x| x.1);
                let src = n.positions[t + 1][j] - n.positions[t][j];
                println!(
                    "t {t} {} slide {s:.2} src step {:.2} y {:.1} rep {:?}",
                    CONTACT_NAMES[k],
                    src.x.hypot(src.z),
                    r.positions[t][j].y,
                    rep.map(|r| (r.residual, r.max_error, r.iterations))
                );
            }
            if r.positions[t][j].y < -0.1 {
                println!(
                    "t {t} {} under floor {:.2}",
                    CONTACT_NAMES[k], r.positions[t][j].y
                );
            }
        }
    }
}
