/* Opened from the file system (file://), a page cannot start the Web Worker that the site search
 * runs in: mark the page so that the stylesheet hides the search box there. `make docs-serve`
 * serves the site over http, search included. */
if (window.location.protocol === "file:") {
  document.documentElement.classList.add("sonine-file");
}
