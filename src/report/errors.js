(function () {
  var log = [];
  function record(m) {
    log.push(String(m));
    document.documentElement.setAttribute('data-errors', String(log.length));
    var e = document.getElementById('relic-errors');
    if (e) { e.hidden = false; e.textContent = log.join('\n'); }
  }
  window.addEventListener('error', function (e) { record('error: ' + e.message); });
  window.addEventListener('unhandledrejection', function (e) { record('unhandled rejection: ' + e.reason); });
  var original = console.error;
  console.error = function () {
    record('console.error: ' + Array.prototype.join.call(arguments, ' '));
    original.apply(console, arguments);
  };
  document.addEventListener('DOMContentLoaded', function () { if (log.length) record('(' + log.length + ' before load)'); });
})();
