#!/usr/bin/env bash
# Regenerates viewer.min.js (three.js with GLTFLoader and OrbitControls, plus relic's viewer.js)
# from the npm packages at the pinned versions below. Needs node and npm, and runs only when the
# viewer changes: the result is committed, and `relic report` embeds it (include_str!), so
# neither building relic nor viewing a report needs node or the network.
#
#   assets/viewer/build.sh            # writes viewer.min.js and LICENSE-three next to this script
set -euo pipefail
THREE_VERSION=0.187.0
ESBUILD_VERSION=0.28.2
here="$(cd "$(dirname "$0")" && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
npm init -y >/dev/null
npm install --no-audit --no-fund --save-exact "three@$THREE_VERSION" "esbuild@$ESBUILD_VERSION" >/dev/null
cp "$here/viewer.js" "$work/viewer.js"
npx esbuild viewer.js --bundle --minify --format=iife --target=es2020 --legal-comments=none \
  --outfile="$work/viewer.min.js"
{
  printf '/* relic report viewer: three.js %s (MIT, see LICENSE-three) with GLTFLoader and OrbitControls; built by assets/viewer/build.sh */\n' "$THREE_VERSION"
  cat "$work/viewer.min.js"
} >"$here/viewer.min.js"
cp node_modules/three/LICENSE "$here/LICENSE-three"
echo "wrote $here/viewer.min.js ($(wc -c <"$here/viewer.min.js") bytes)"
