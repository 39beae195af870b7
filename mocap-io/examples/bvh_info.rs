//! Reads a BVH file, prints its hierarchy and frame table, and optionally writes it back.
//!
//! ```text
//! cargo run -p mocap-io --example bvh_info -- clip.bvh [copy.bvh]
//! ```
//! The copy holds the very same values (shortest exact decimal form), tab-indented.

use mocap_io::Bvh;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let Some(input) = args.next() else {
        eprintln!("usage: bvh_info <clip.bvh> [copy.bvh]");
        std::process::exit(2);
    };
    let bvh = Bvh::read_file(&input)?;
    println!(
        "{input}: {} joints, {} channels, {} frames at {:.3} fps",
        bvh.joints().len(),
        bvh.channel_count(),
        bvh.frame_count(),
        bvh.fps()
    );
    for joint in bvh.joints() {
        let parent = joint.parent.map_or("-", |p| bvh.joints()[p].name.as_str());
        let channels: Vec<&str> = joint.channels.iter().map(|c| c.name()).collect();
        println!(
            "  {:<24} parent {:<20} offset {:?} channels [{}]",
            joint.name,
            parent,
            joint.offset,
            channels.join(" ")
        );
    }
    if let Some(output) = args.next() {
        bvh.write_file(&output)?;
        assert_eq!(
            Bvh::read_file(&output)?,
            bvh,
            "the copy reads back the same"
        );
        println!("wrote {output}");
    }
    Ok(())
}
