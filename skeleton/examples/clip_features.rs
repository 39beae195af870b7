//! A clip on the canonical body: its joint map, body, features and foot contacts.
//!
//! ```text
//! cargo run -p mocap-skeleton --example clip_features -- clip.bvh
//! ```

use mocap_skeleton::{Body, CONTACT_NAMES, JOINT_NAMES, MappedClip, features, foot_contacts};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: clip_features <clip.bvh>");
        std::process::exit(2);
    };
    let clip = MappedClip::read(&path, None)?;
    let positions = clip.positions_60fps();
    println!(
        "{path}: map {}, {} cm per unit, {} frames at 60 fps",
        clip.map.name,
        clip.unit,
        positions.len()
    );

    let body = Body::measure_median(&positions);
    for (child, name) in JOINT_NAMES.iter().enumerate().skip(1) {
        println!("  bone to {name:<13} {:6.2} cm", body.length(child));
    }
    println!(
        "  ratios to the reference body: {:.3?}",
        body.ratios_to(&Body::reference())
    );

    let values = features(&positions);
    println!("  frame 0 features (69): {:.2?}", &values[0][..]);
    let contacts = foot_contacts(&positions);
    for (k, name) in CONTACT_NAMES.iter().enumerate() {
        let count = contacts.iter().filter(|c| c[k]).count();
        println!(
            "  {name:<10} in contact on {count} of {} frames",
            contacts.len()
        );
    }
    Ok(())
}
