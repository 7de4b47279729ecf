//! Where the generated code finds the core crate.
//!
//! Users depend on the facade `graphopt` (which re-exports the core as `graphopt::core`), or on
//! `graphopt-core` directly, possibly renamed; the types crate and the core's own tests use
//! the derive too. The path is, in this order:
//!
//! 1. `crate = path` in the attribute, as the user wrote it (serde's `#[serde(crate = ...)]`);
//! 2. the user's `Cargo.toml` (through `proc-macro-crate`, which follows renames and workspace
//!    dependencies): a dependency on `graphopt-core` gives `::<its name>`, the core itself
//!    `::graphopt_core` (its `extern crate self as graphopt_core;` makes that path work in
//!    its library as in its tests), a dependency on `graphopt` gives `::<its name>::core`, the
//!    facade itself `::graphopt::core` (it has `extern crate self as graphopt;`);
//! 3. `::graphopt_core` when no manifest can be read (a build without cargo).
//!
//! A manifest that names neither crate is a compile error saying what to add.

use proc_macro2::{Span, TokenStream};
use proc_macro_crate::{crate_name, Error, FoundCrate};
use quote::{format_ident, quote, ToTokens};
use syn::Path;

use crate::valid::Ctxt;

/// The core crate's package name.
const CORE: &str = "graphopt-core";
/// The facade's package name.
const FACADE: &str = "graphopt";

/// The path to the core crate, for generated code. Records an error in `cx` (and returns the
/// default path) when the user's manifest depends on neither crate.
pub fn core_path(cx: &Ctxt, explicit: Option<&Path>, derive: &str) -> TokenStream {
    if let Some(p) = explicit {
        return p.to_token_stream();
    }
    let fallback = quote!(::graphopt_core);
    match crate_name(CORE) {
        Ok(FoundCrate::Itself) => return fallback,
        Ok(FoundCrate::Name(n)) => {
            let n = format_ident!("{}", n);
            return quote!(::#n);
        }
        Err(Error::CrateNotFound { .. }) => {}
        Err(_) => return fallback,
    }
    match crate_name(FACADE) {
        Ok(FoundCrate::Itself) => quote!(::graphopt::core),
        Ok(FoundCrate::Name(n)) => {
            let n = format_ident!("{}", n);
            quote!(::#n::core)
        }
        Err(Error::CrateNotFound { path, .. }) => {
            cx.error(
                Span::call_site(),
                format!(
                    "`#[derive({derive})]` needs the `graphopt` crate (or `graphopt-core`): \
                     {} depends on neither; add `graphopt` to its [dependencies], or name \
                     the path with `#[{}(crate = ...)]`",
                    path.display(),
                    derive.to_lowercase()
                ),
            );
            fallback
        }
        Err(_) => fallback,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The path found for a crate whose manifest has these `[dependencies]` (`CARGO_MANIFEST_DIR`
    /// pointed at a scratch manifest, as cargo points it at the user's), or the error message.
    fn resolve(dir: &std::path::Path, deps: &str) -> Result<String, String> {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(
            dir.join("Cargo.toml"),
            format!(
                "[package]\nname = \"user\"\nversion = \"0.1.0\"\nedition = \"2021\"\n\n\
                 [dependencies]\n{deps}\n"
            ),
        )
        .unwrap();
        std::env::set_var("CARGO_MANIFEST_DIR", dir);
        let cx = Ctxt::default();
        let path = core_path(&cx, None, "Edge").to_string().replace(' ', "");
        cx.check().map(|()| path).map_err(|e| e.to_string())
    }

    // One test, so that nothing else runs while it points `CARGO_MANIFEST_DIR` elsewhere.
    #[test]
    fn the_core_is_found_through_whichever_crate_the_user_depends_on() {
        let root =
            std::env::temp_dir().join(format!("graphopt-derive-krate-{}", std::process::id()));
        let saved = std::env::var_os("CARGO_MANIFEST_DIR");
        let cases = [
            ("facade", "graphopt = \"0.1\"", Ok("::graphopt::core")),
            (
                "renamed-facade",
                "go = { package = \"graphopt\", version = \"0.1\" }",
                Ok("::go::core"),
            ),
            ("core", "graphopt-core = \"0.1\"", Ok("::graphopt_core")),
            (
                "renamed-core",
                "gc = { package = \"graphopt-core\", version = \"0.1\" }",
                Ok("::gc"),
            ),
            (
                "both",
                "graphopt = \"0.1\"\ngraphopt-core = \"0.1\"",
                Ok("::graphopt_core"),
            ),
            (
                "neither",
                "nalgebra = \"0.34\"",
                Err("needs the `graphopt` crate"),
            ),
        ];
        let got: Vec<_> = cases
            .iter()
            .map(|(name, deps, _)| resolve(&root.join(name), deps))
            .collect();
        match saved {
            Some(v) => std::env::set_var("CARGO_MANIFEST_DIR", v),
            None => std::env::remove_var("CARGO_MANIFEST_DIR"),
        }
        let _ = std::fs::remove_dir_all(&root);
        for ((name, _, want), got) in cases.iter().zip(got) {
            match (want, got) {
                (Ok(w), Ok(g)) => assert_eq!(&g, w, "{name}"),
                (Err(w), Err(g)) => assert!(
                    g.contains(w) && g.contains("#[edge(crate = ...)]"),
                    "{name}: {g}"
                ),
                (w, g) => panic!("{name}: expected {w:?}, got {g:?}"),
            }
        }
        // An explicit path wins over the manifest.
        let p: Path = syn::parse_quote!(my::re::export);
        let cx = Ctxt::default();
        assert_eq!(
            core_path(&cx, Some(&p), "Vertex")
                .to_string()
                .replace(' ', ""),
            "my::re::export"
        );
        assert!(cx.check().is_ok());
    }
}
