//! Man pages and shell completions, rendered from the clap definitions so that they can never
//! drift from `--help`. `cli-tests/generated.rs` compares the committed `man/` and
//! `completions/` with these and rewrites them when `FALLTOOL_REGENERATE=1`.

use clap::CommandFactory;
use clap_complete::Shell;
use clap_mangen::Man;
use clap_mangen::roff::{Roff, bold, roman};

use crate::cli::Cli;
use crate::commands::files_doc;

/// (file name under `man/`, contents) for `falltool.1` and one page per subcommand.
pub fn man_pages() -> Vec<(String, Vec<u8>)> {
    let mut cmd = Cli::command();
    cmd.build();
    let mut pages = vec![("falltool.1".to_string(), render_page(&cmd, None))];
    for sub in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
        let name = sub.get_name().to_string();
        let page_cmd = sub
            .clone()
            .name(format!("falltool-{name}"))
            .bin_name(format!("falltool {name}"))
            .version(env!("CARGO_PKG_VERSION"));
        pages.push((
            format!("falltool-{name}.1"),
            render_page(&page_cmd, Some(&name)),
        ));
    }
    pages
}

fn render_page(cmd: &clap::Command, subcommand: Option<&str>) -> Vec<u8> {
    let man = Man::new(cmd.clone())
        .date("")
        .source(format!("falltool {}", env!("CARGO_PKG_VERSION")));
    let mut out = Vec::new();
    // Writing to a Vec cannot fail.
    let _ = man.render_title(&mut out);
    let _ = man.render_name_section(&mut out);
    let _ = man.render_synopsis_section(&mut out);
    let _ = man.render_description_section(&mut out);
    let _ = man.render_options_section(&mut out);
    if cmd.has_subcommands() {
        let _ = man.render_subcommands_section(&mut out);
    }
    if cmd.get_after_long_help().is_some() || cmd.get_after_help().is_some() {
        let _ = man.render_extra_section(&mut out);
    }
    let mut files = Roff::new();
    files.control("SH", ["FILES"]);
    match subcommand {
        Some(name) => {
            for f in files_doc(name) {
                files.control("TP", []);
                files.text([bold(f.path)]);
                files.text([roman(f.what)]);
            }
        }
        None => {
            files.text([roman(
                "Each subcommand's page lists exactly what it reads and writes. Every run that \
                 writes an output folder also writes manifest.json into it.",
            )]);
        }
    }
    let _ = files.to_writer(&mut out);
    let mut exit = Roff::new();
    exit.control("SH", ["EXIT STATUS"]);
    exit.text([roman(
        "0 success; 1 a check requested on the command line failed; 2 an error (bad input, \
         unreadable file, invalid flag). Errors are printed on stderr as \"error: ...\" \
         followed by \"caused by: ...\" lines.",
    )]);
    let _ = exit.to_writer(&mut out);
    let _ = man.render_version_section(&mut out);
    out
}

/// (file name under `completions/`, contents) for bash, zsh and fish.
pub fn completions() -> Vec<(String, Vec<u8>)> {
    [
        (Shell::Bash, "falltool.bash"),
        (Shell::Zsh, "_falltool"),
        (Shell::Fish, "falltool.fish"),
    ]
    .into_iter()
    .map(|(shell, file)| {
        let mut cmd = Cli::command();
        let mut out = Vec::new();
        clap_complete::generate(shell, &mut cmd, "falltool", &mut out);
        (file.to_string(), out)
    })
    .collect()
}
